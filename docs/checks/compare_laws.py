import json, numpy as np
ours = json.load(open('ours4.json'))
for bi in range(2):
    try:
        pp = json.load(open(f'ppopt_block{bi}.json'))
    except FileNotFoundError:
        continue
    ol = [np.array(l) for l in ours[bi]['laws']]
    pl = [np.array(r['law']) for r in pp['regions']]
    def close(a, b):
        return np.max(np.abs(a - b)) <= 1e-6 * (1 + np.max(np.abs(a)))
    # distinct PPOPT laws
    distinct = []
    for l in pl:
        if not any(close(l, d) for d in distinct):
            distinct.append(l)
    missing = [i for i, l in enumerate(pl) if not any(close(l, o) for o in ol)]
    extra = [i for i, o in enumerate(ol) if not any(close(o, l) for l in pl)]
    print(f"block {bi}: PPOPT {len(pl)} regions, {len(distinct)} distinct laws; ours {ours[bi]['regions']} regions, {len(ol)} laws; PPOPT regions whose law we lack: {len(missing)}; our laws PPOPT lacks: {len(extra)}")
    for i in missing[:10]:
        print("   missing: active set", pp['regions'][i]['active'])
