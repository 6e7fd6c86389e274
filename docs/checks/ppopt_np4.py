import json, sys, time
import numpy as np
from ppopt.mpqp_program import MPQP_Program
from ppopt.mp_solvers.solve_mpqp import solve_mpqp, mpqp_algorithm

d = json.load(open(sys.argv[1]))
H = np.array(d['h']); F = np.array(d['f']); f0 = np.array(d['f0'])
G = np.array(d['g']); w = np.array(d['w']); S = np.array(d['s']); box = np.array(d['param_box'])
blocks = [([0,1,4,5,8,9,12,13],[0,1,2,3,8]), ([2,3,6,7,10,11,14,15],[4,5,6,7,9])]
for ui, pi in blocks:
    others_u = [j for j in range(H.shape[0]) if j not in ui]
    others_p = [j for j in range(S.shape[1]) if j not in pi]
    rows = [r for r in range(G.shape[0]) if np.all(G[r, others_u] == 0) and np.all(S[r, others_p] == 0) and np.any(G[r, ui] != 0)]
    Q = H[np.ix_(ui, ui)]; Hp = F[np.ix_(ui, pi)]; c = f0[ui]
    A = G[np.ix_(rows, ui)]; b = w[rows]; Fp = S[np.ix_(rows, pi)]
    npar = len(pi)
    A_t = np.vstack([np.eye(npar), -np.eye(npar)]); b_t = np.concatenate([box[pi,1], -box[pi,0]])
    prog = MPQP_Program(A, b.reshape(-1,1), c.reshape(-1,1), Hp, Q, A_t, b_t.reshape(-1,1), Fp)
    prog.process_constraints()
    t = time.time()
    sol = solve_mpqp(prog, mpqp_algorithm.geometric)
    dt = time.time() - t
    regs = sol.critical_regions
    laws = set()
    for cr in regs:
        K = np.round(np.hstack([cr.A, cr.b]) * 1e6).astype(np.int64)
        laws.add(K.tobytes())
    actives = set(tuple(sorted(cr.active_set)) for cr in regs)
    print(f"block u{ui}: {len(rows)} rows, PPOPT {len(regs)} regions, {len(actives)} active sets, {len(laws)} distinct laws, {dt:.1f} s", flush=True)
    # the regions' active sets and Chebyshev-ish points for comparison
    out = [{"active": [int(a) for a in cr.active_set], "law": np.hstack([cr.A, cr.b]).tolist(), "E": cr.E.tolist(), "f": cr.f.tolist()} for cr in regs]
    json.dump({"rows": rows, "regions": out}, open(f"ppopt_block{blocks.index((ui,pi))}.json", "w"))
