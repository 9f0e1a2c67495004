#!/usr/bin/env python3
"""Flock against fogleman/sdf (sdf-fork) in one benchmark run, on this machine.

Usage: python3 tests/bench/vs_fogleman.py [--flockc target/release/flockc]

Creates (once) the venv of tests/golden/generate.py, then for each model measures in the same
run: fogleman/sdf evaluating the 1,000,000 points of a 100^3 grid over [-1.5, 1.5]^3 and
Flock's `flockc bench` on the same grid (one core): the batch kernel on the points as an
array, and the grid evaluator (`PrunedEval`: the tape pruned per region by interval
arithmetic, the box kernel hoisting what does not depend on x), alternating, five rounds
each, fastest and median reported; and meshing fogleman's README example at 2**22 samples
with 2 workers against `flockc mesh`. Prints the ratios and writes
tests/bench/vs_fogleman.json.
"""
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
VENV = os.environ.get('FLOCK_SDF_VENV', '/tmp/flock-sdf-venv')

MODELS = {
    'sphere': 'f = sphere(1)',
    'readme_csg': 'f = sphere(1) & box(1.5)\nc = cylinder(0.5)\nf -= c.orient(X) | c.orient(Y) | c.orient(Z)',
    'smooth_twist': 'f = rounded_box((1.5, 1.5, 2.5), 0.1).twist(pi / 2) | sphere(0.8).translate(1.25 * Z).k(0.3) | torus(1, 0.2).k(0.2) - cylinder(0.3).k(0.1)',
}


def in_venv():
    vpy = os.path.join(VENV, 'bin', 'python')
    if os.path.realpath(sys.prefix) == os.path.realpath(VENV):
        return
    if not os.path.exists(vpy):
        subprocess.check_call([sys.executable, '-m', 'venv', VENV])
        subprocess.check_call([vpy, '-m', 'pip', 'install', '-q', 'sdf-fork', 'numpy', 'scipy', 'scikit-image', 'Pillow', 'matplotlib', 'meshio'])
    os.execv(vpy, [vpy, os.path.abspath(__file__)] + sys.argv[1:])


def fogleman_eval(src, n=1_000_000):
    """One timed evaluation of 1,000,000 points (after a warm-up); Mpts/s."""
    import numpy as np
    import sdf  # noqa: F401
    scope = {}
    exec('from sdf import *\n' + src, scope)
    f = scope['f']
    side = round(n ** (1 / 3))
    g = np.linspace(-1.5, 1.5, side)
    pts = np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3)
    f(pts)
    t = time.perf_counter()
    f(pts)
    return len(pts) / (time.perf_counter() - t) / 1e6


def fogleman_mesh(src, workers=2):
    import sdf
    scope = {}
    exec('from sdf import *\n' + src, scope)
    f = scope['f']
    t = time.perf_counter()
    tris = sdf.mesh.generate(f, samples=2 ** 22, workers=workers, verbose=False) if hasattr(sdf, 'mesh') and hasattr(sdf.mesh, 'generate') else f.generate(samples=2 ** 22, workers=workers, verbose=False)
    return time.perf_counter() - t, len(tris) // 3


def flock_bench(flockc, src):
    with tempfile.NamedTemporaryFile('w', suffix='.flock', delete=False) as fh:
        fh.write(src + '\n')
        path = fh.name
    out = subprocess.check_output([flockc, 'bench', path, '--points', '1000000', '--format', 'json', '--bounds', '-1.5,-1.5,-1.5,1.5,1.5,1.5'])
    return json.loads(out)


def flock_mesh(flockc, src):
    with tempfile.NamedTemporaryFile('w', suffix='.flock', delete=False) as fh:
        fh.write(src + '\n')
        path = fh.name
    out_stl = path + '.stl'
    runs, mesh_ms = [], []
    for _ in range(3):
        t = time.perf_counter()
        out = subprocess.check_output([flockc, 'mesh', path, '-o', out_stl, '--samples', str(2 ** 22)], text=True)
        runs.append(time.perf_counter() - t)
        mesh_ms.append(float(out.split('meshed in ')[1].split(' ms')[0]))
    return statistics.median(runs), statistics.median(mesh_ms) / 1e3


def main():
    in_venv()
    flockc = os.path.join(ROOT, 'target', 'release', 'flockc')
    if '--flockc' in sys.argv:
        flockc = sys.argv[sys.argv.index('--flockc') + 1]
    results = {}
    rounds = 5
    for name, src in MODELS.items():
        # Alternate the two so that load from elsewhere on the machine hits both alike; noise
        # only ever slows a run down, so the fastest of each is compared (the medians too).
        fogs, fls = [], []
        for _ in range(rounds):
            fogs.append(fogleman_eval(src))
            fls.append(flock_bench(flockc, src))
        fog, fog_med = max(fogs), statistics.median(fogs)
        batch = [r['batch_mpts'] for r in fls]
        best = max(fls, key=lambda r: r['batch_mpts'])
        fl_med = statistics.median(batch)
        grid = [r['grid_mpts'] for r in fls]
        grid_best, grid_med = max(grid), statistics.median(grid)
        results[name] = {'fogleman_mpts': fog, 'fogleman_median_mpts': fog_med, 'flock_batch_mpts': best['batch_mpts'],
                         'flock_batch_median_mpts': fl_med, 'flock_quick_batch_mpts': best['quick_batch_mpts'],
                         'flock_scalar_mpts': best['scalar_mpts'], 'flock_grad_mpts': best['grad_mpts'],
                         'flock_interp_mpts': best['interp_mpts'], 'flock_compile_ms': min(r['compile_ms'] for r in fls),
                         'batch_over_fogleman': best['batch_mpts'] / fog, 'median_over_median': fl_med / fog_med,
                         'flock_grid_mpts': grid_best, 'flock_grid_median_mpts': grid_med,
                         'flock_grid_cold_ms': min(r['grid_cold_ms'] for r in fls), 'flock_grid_tapes': best['grid_tapes'],
                         'grid_over_fogleman': grid_best / fog, 'grid_median_over_median': grid_med / fog_med}
        print(f"{name:14} fogleman {fog:8.1f} Mpts/s | flock batch {best['batch_mpts']:8.1f} scalar {best['scalar_mpts']:7.1f} "
              f"grad {best['grad_mpts']:7.1f} interp {best['interp_mpts']:6.1f} | batch/fogleman {best['batch_mpts'] / fog:6.1f}x "
              f"(fastest of {rounds}; medians {fl_med:.0f} / {fog_med:.1f} = {fl_med / fog_med:.1f}x)")
        print(f"{'':14} flock grid (pruned, box kernel) {grid_best:8.1f} Mpts/s | grid/fogleman {grid_best / fog:6.1f}x "
              f"(medians {grid_med:.0f} / {fog_med:.1f} = {grid_med / fog_med:.1f}x)")
    fog_s, tris = fogleman_mesh(MODELS['readme_csg'])
    whole_s, fl_s = flock_mesh(flockc, MODELS['readme_csg'])
    results['mesh_readme_2pow22'] = {'fogleman_s': fog_s, 'fogleman_triangles': tris, 'flock_mesh_s': fl_s,
                                     'flock_whole_process_s': whole_s, 'speedup': fog_s / fl_s, 'speedup_whole_process': fog_s / whole_s}
    print(f"mesh README example at 2**22 samples: fogleman {fog_s:.2f} s ({tris} triangles, 2 workers); flock {fl_s * 1e3:.0f} ms meshing "
          f"({fog_s / fl_s:.0f}x), {whole_s:.2f} s whole process incl. compile and writing the STL ({fog_s / whole_s:.1f}x)")
    with open(os.path.join(HERE, 'vs_fogleman.json'), 'w') as fh:
        json.dump(results, fh, indent=2)


if __name__ == '__main__':
    main()
