import sys, json
sys.path.insert(0, '/work/wt-solver')
import numpy as np
from lgpjax.nlp import NLPProblem, Obstacle, Waypoint
from lgpjax.nlp.io import problem_to_json
n = int(sys.argv[1]); rng = np.random.default_rng(0)
with open(sys.argv[2], "w") as f:
    for k in range(n):
        g = rng.uniform(1.5, 3.0, 2)
        c = 0.5 * g + rng.normal(0, 0.3, 2)
        p = NLPProblem(f"p{k}", (0.0, 0.0), 30, (Waypoint(30, tuple(g), 0.2),), (Obstacle(tuple(c), 0.2),))
        f.write(json.dumps(problem_to_json(p)) + "\n")
