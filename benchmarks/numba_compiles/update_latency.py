"""The whole OnlineClassifier.update_into of a 1 ms block (bench_online_latency's update_latency, gc paused, one
core), p50 and p99 over 7,000 blocks after as many: ``python benchmarks/numba_compiles/update_latency.py MODEL.pt``
from the repository root; run it for two trees in turn (``PYTHONPATH=<tree>/src``) to compare them."""
import sys, os, numpy as np
sys.path.insert(0, os.path.join(os.getcwd(), "benchmarks"))
import bench_online_latency as b
from phri.grinding import simulate
from phri.models import load_state_model
cpu = b.pin_one_core()
model = load_state_model(sys.argv[1])
test = simulate(n_episodes=1, seed=99).episode_recording(0)
lat = b.update_latency(model, test, 7000, gc_paused=True, into=True) * 1e6
lat2 = b.update_latency(model, test, 7000, gc_paused=True, into=True) * 1e6
print(f"{os.getcwd()} p50 {np.percentile(lat2, 50):.1f} us p99 {np.percentile(lat2, 99):.1f} us (first pass p50 {np.percentile(lat, 50):.1f}) load {os.getloadavg()[0]:.1f}")
