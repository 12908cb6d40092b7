# YOLO-OBB over a ±8 m crop at 320 px (models/yolo_obb_xs.onnx: the same weights
# as the 640 px / ±16 m default, 5 cm per input px either way), ~4x less
# inference. Measured (BENCHMARKS.md): better on small apartments, worse on
# large halls:
#   R2V plans 0001-0040, median wall F1   320 px 0.709   640 px 0.690
#   simulated garage (25 x 15 m), 3 seeds 320 px 0.59    640 px 0.85
# Use: bevstruct run SEQ --config configs/yolo_320.yaml
# (model_path resolves beside this file)
detector: yolo
yolo:
  model_path: ../models/yolo_obb_xs.onnx
  input_px: 320
  crop_half_extent_m: 8.0
