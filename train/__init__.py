"""The train stage: the trt_pose-style ResNet-18 keypoint detector.

Modules: ``config`` (train.yaml dataclasses), ``model`` (resnet18_baseline_att
in plain torch), ``targets`` (cmap/paf targets, masked MSE), ``data`` (COCO ->
network tensors, crop, augmentation), ``fit`` (training loop, DDP), ``evaluate``
(pixel errors, PCK, COCO AP), ``export`` (ONNX / TorchScript / TensorRT +
model.json), ``checkpoint``, ``synthetic`` (blob datasets for tests), and
``api`` (the stage functions the CLI and the demo call).
"""
