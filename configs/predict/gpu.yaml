# A larger predictor for one GPU (e.g. `lgpjax predict train --config configs/predict/gpu.yaml` on an
# H100 with the CUDA build of JAX). Same model family as configs/predict/default.yaml, more of
# everything; training throughput: `python bench/predict_train.py --config configs/predict/gpu.yaml`.
name: gpu
windows:
  train_chunks: 3
  stride_frames: 2
  max_train_windows: 150000
  max_test_windows: 10000
model:
  hidden: 512
train:
  steps: 20000
  batch_size: 256
  learning_rate: 0.001
  warmup_steps: 500
  checkpoint_every: 2000
