"""The per-strategy tables of docs/results/ from a `rfx compare` CSV (standard library only).

    python3 scripts/summarize.py results/pendulum_ensemble_25ep.csv 0.03 swing-up keep-down

Arguments: the CSV (or several, joined by commas, read as one table), the max-sigma threshold of the "first episode" column, and the two tasks'
names: the CSV's columns of that name (CSVs written before tasks named their columns have
`swing_or_balance` and `second_task` instead, read in that order). Mean ± sample sd over seeds;
the last column sums plan, fit and zero-shot seconds per run. CSVs that measured the model
against the truth (`mean_error`, `coverage` columns) add the last episode's mean error and
coverage on the reference set after the σ columns.
"""
import csv, sys, statistics as st
from collections import defaultdict
rows=[r for f in sys.argv[1].split(',') for r in csv.DictReader(open(f))]
thr=float(sys.argv[2]) if len(sys.argv)>2 else 0.03
t1=sys.argv[3] if len(sys.argv)>3 else "task 1"
t2=sys.argv[4] if len(sys.argv)>4 else "task 2"
c1,c2=(t1,t2) if rows and t1 in rows[0] else ('swing_or_balance','second_task')
runs=defaultdict(list)
for r in rows:
    runs[(r['strategy'],r['seed'])].append(r)
def ms(v,d):
    if not v: return '–'
    m=st.mean(v)
    return f"{m:.{d}f} ± {st.stdev(v):.{d}f}" if len(v)>1 else f"{m:.{d}f}"
strategies=[]
for (s,_) in runs:
    if s not in strategies: strategies.append(s)
last=max(int(r['episode']) for r in rows)
cks=[e for e in (1,5,10) if e<last]+[last]
truth='mean_error' in rows[0] and 'coverage' in rows[0]
tcols=f" | ref mean err ep {last} | ref coverage ep {last}" if truth else ""
print("| strategy | " + " | ".join(f"ref max σ ep {e}" for e in cks) + f" | wide max σ ep {last}{tcols} | first ep ref max σ ≤ {thr} | {t1} final | {t1} best | {t2} final | plan+fit+zero-shot s |")
print("|---"*(len(cks)+7+2*truth)+"|")
for s in strategies:
    seeds=[k for k in runs if k[0]==s]
    cols=[]
    for e in cks:
        cols.append(ms([float(r['max_sigma']) for k in seeds for r in runs[k] if r['set']=='reference' and int(r['episode'])==e],4))
    wide=ms([float(r['max_sigma']) for k in seeds for r in runs[k] if r['set']=='wide' and int(r['episode'])==last],4)
    tvals=""
    if truth:
        at=[r for k in seeds for r in runs[k] if r['set']=='reference' and int(r['episode'])==last]
        tvals=f" | {ms([float(r['mean_error']) for r in at],4)} | {ms([float(r['coverage']) for r in at],3)}"
    firsts=[]
    for k in seeds:
        f=[int(r['episode']) for r in runs[k] if r['set']=='reference' and float(r['max_sigma'])<=thr]
        firsts.append(str(min(f)) if f else 'never')
    fin=[];best=[];fin2=[];secs=[]
    for k in seeds:
        ref=[r for r in runs[k] if r['set']=='reference']
        z=[float(r[c1]) for r in ref if r.get(c1,'')!='']
        z2=[float(r[c2]) for r in ref if r.get(c2,'')!='']
        if z: fin.append(z[-1]); best.append(max(z))
        if z2: fin2.append(z2[-1])
        secs.append(sum(float(r['plan_seconds'])+float(r['fit_seconds'])+float(r['zero_shot_seconds']) for r in ref))
    print(f"| {s} | " + " | ".join(cols) + f" | {wide}{tvals} | {', '.join(firsts)} | {ms(fin,1)} | {ms(best,1)} | {ms(fin2,1)} | {ms(secs,0)} |")
