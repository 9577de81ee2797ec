"""Summary of a campaign's sweep.csv: cone exits by path feasibility (speed limit from the notes)."""
import csv, sys, math, re
rows = list(csv.DictReader(open(sys.argv[1] + '/sweep.csv')))
log = open(sys.argv[2]).read()
# beyond-limit runs named in the notes (speeds); the lowest such speed is the limit
infeasible = sorted(float(m) for m in re.findall(r'trajectory.speed=([0-9.]+): .*beyond the limits', log))
lim = min(infeasible) if infeasible else math.inf
def f(r, k):
    try: return float(r[k])
    except ValueError: return math.nan
for name, sel in [('within the limits (speed < %.3f)' % lim, lambda r: f(r, 'trajectory.speed') < lim),
                  ('beyond the limits', lambda r: f(r, 'trajectory.speed') >= lim)]:
    rs = [r for r in rows if sel(r)]
    bad = [r for r in rs if f(r, 'min_h') < 0]
    rel = [r for r in rs if f(r, 'relaxed_steps') > 0]
    print(f'{name}: {len(rs)} runs; min h < 0 in {len(bad)}', end='')
    if bad: print(f' (worst {min(f(r,"min_h") for r in bad):+.2e})', end='')
    print(f'; relaxed in {len(rel)} runs (max {max([f(r,"relaxed_steps") for r in rs] or [0]):.0f} steps);'
          f' min h overall {min(f(r,"min_h") for r in rs):+.4f}; RMS max {max(f(r,"position_rms") for r in rs)*100:.1f} cm;'
          f' outcomes {sorted(set(r["outcome"] for r in rs))}')
    for r in sorted(bad, key=lambda r: f(r, 'min_h'))[:5]:
        print(f'   speed {f(r,"trajectory.speed"):.3f} scale {f(r,"disturbances.scale"):.3f} seed {r["seed"]}: min h {f(r,"min_h"):+.2e}, relaxed {r["relaxed_steps"]}, RMS {f(r,"position_rms")*100:.1f} cm')
