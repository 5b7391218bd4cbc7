import json, sys, statistics as st
from collections import defaultdict
rows=[json.loads(l) for f in sys.argv[1:] for l in open(f) if l.strip()]
d=defaultdict(dict)
for r in rows:
    if r["cpu_s"] is not None: d[(r["config"],r["round"])][r["program"]]=r["cpu_s"]
cfgs=[]
for r in rows:
    if r["config"] not in cfgs: cfgs.append(r["config"])
loads=[r["load"] for r in rows]
print(f"load 1-min: {min(loads):.1f}-{max(loads):.1f}")
print("| scene | before | after | csg | after/before | after/csg | before/csg |")
print("|---|---|---|---|---|---|---|")
def med(x): return st.median(x) if x else float('nan')
for c in cfgs:
    rs=[v for (cc,_),v in d.items() if cc==c]
    g=lambda p:[v[p] for v in rs if p in v]
    ratio=lambda p,q:[v[p]/v[q] for v in rs if p in v and q in v]
    if 'o' in ''.join(v.keys().__repr__() for v in rs) and g('opaque') and not g('after'):
        print(f"| {c} | | {med(g('opaque')):.3f} (opaque) | | | | |"); continue
    print(f"| {c} | {med(g('before')):.3f} | {med(g('after')):.3f} | {med(g('csg')):.3f} | {med(ratio('after','before')):.2f} | {med(ratio('after','csg')):.2f} | {med(ratio('before','csg')):.2f} |")
