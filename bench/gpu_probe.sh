# One device call: what the GPU machine has, then the NLP solver on 4096 NLPs of T = 450.
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
python3 - <<'PY'
import importlib, sys
print(sys.version)
for m in ("jax", "numpy", "h5py", "yaml", "tqdm", "matplotlib", "PIL", "flax", "optax", "mujoco", "casadi", "scipy"):
    try:
        mod = importlib.import_module(m); print(m, getattr(mod, "__version__", "?"))
    except Exception as e:
        print(m, "MISSING", type(e).__name__)
import jax; print(jax.devices())
PY
export PYTHONUNBUFFERED=1
python3 bench/nlp.py gpu --n 4096 --distinct 512 --configs float32:2:kernel:compact,float32:2:kernel,float64:2:kernel:compact,float32:8:scan:compact --repeats 3 2>&1 | tee $OUT/gpu1.log
cp bench/results/nlp_gpu_*.json $OUT/ 2>/dev/null
