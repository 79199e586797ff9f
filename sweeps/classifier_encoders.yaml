# The paper's classifier table: Swin-T against ViT, MobileNetV2 and ResNet-50, one job each,
# then <sweep dir>/classifier_encoders.md and .csv (conf/hydra/callbacks/classifier_table.yaml).
#   python -m enead.sweep classifier_encoders [+smoke=ci] [more overrides]
experiment: classifier
overrides:
  - classifier/encoder=swin_t,vit,mobilenet,resnet50
  - hydra/callbacks=classifier_table
