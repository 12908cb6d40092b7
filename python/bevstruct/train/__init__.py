"""Training tooling for the YOLO-OBB detector (issue 7): data, model, loss, metrics, training."""
