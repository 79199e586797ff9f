"""The scenario-difficulty classifier: labelled surround-view images, a timm encoder with an
MLP head (a LightningModule) and the paper's MC-dropout rule. docs/classifier.md."""
