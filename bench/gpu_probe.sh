set -x
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
python3 -c "import jax, numpy, sys; print(sys.version, jax.__version__, numpy.__version__, jax.devices())"
python3 -m pip list 2>/dev/null | grep -i -E "^(h5py|matplotlib|pyyaml|PyYAML|tqdm|mujoco|flax|optax|orbax|casadi|pillow|scipy|chex) " 
export PYTHONUNBUFFERED=1
python3 bench/nlp.py gpu --n 4096 --distinct 512 --configs float32:2:kernel:compact,float32:2:kernel,float64:2:kernel:compact,float32:8:scan:compact --repeats 3 2>&1 | tee $OUT/gpu1.log
cp bench/results/nlp_gpu_*.json $OUT/ 2>/dev/null
