import json, sys, subprocess, numpy as np
from scipy.optimize import linprog
ours = json.load(open('ours4.json'))
blocks = [([0,1,4,5,8,9,12,13],[0,1,2,3,8]), ([2,3,6,7,10,11,14,15],[4,5,6,7,9])]
lines=[]; meta=[]
for bi in range(2):
    pp = json.load(open(f'ppopt_block{bi}.json'))
    ol = [np.array(l) for l in ours[bi]['laws']]
    close = lambda a, b: np.max(np.abs(a - b)) <= 1e-6 * (1 + np.max(np.abs(a)))
    for r in pp['regions']:
        law = np.array(r['law'])
        if any(close(law, o) for o in ol): continue
        E = np.array(r['E']); f = np.array(r['f']).ravel(); n = E.shape[1]
        res = linprog(np.r_[np.zeros(n), -1.0], A_ub=np.c_[E, np.linalg.norm(E, axis=1)], b_ub=f, bounds=[(None, None)]*n + [(0, None)])
        x = res.x[:n]
        p = np.zeros(10); p[blocks[bi][1]] = x
        lines.append(" ".join(f"{v:.17e}" for v in p)); meta.append((bi, r['active'], res.x[n], law[:, :n] @ x + law[:, n]))
out = subprocess.run(["target/release/examples/lookup_points", "np4.mcat"], input="\n".join(lines)+"\n", capture_output=True, text=True).stdout.split("\n")
for (bi, act, rad, upp), o in zip(meta, out):
    parts = o.split(); where = parts[0]
    uo = np.array([float(v) for v in parts[1:]])[blocks[bi][0]]
    print(f"block {bi} {act}: radius {rad:.1e}; ours {where}, |u - PPOPT's| = {np.max(np.abs(uo - upp)):.2e}")
