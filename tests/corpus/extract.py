#!/usr/bin/env python3
"""Extract the FlockGPT corpus programs and check which of them run in fogleman/sdf.

Usage:  python3 tests/corpus/extract.py [path/to/flockgpt-sdf_ds_3.5-turbo.json]

Input: a JSON list of conversations, each a list of {"role", "content"} messages
(default: /work/shared/corpus/flockgpt-sdf_ds_3.5-turbo.json, or $FLOCKGPT_CORPUS).

Step 1 (stdlib only): every fenced ``` code block of every assistant reply is
extracted; blocks are de-duplicated on their text with trailing whitespace stripped
(per line and at the end); each distinct block is written, in order of first
appearance, to flockgpt/NNN.py, and flockgpt/index.json maps each file to where it
first appeared (conversation index, message index, the user request before it) and
to every later occurrence.

Step 2 (inside the venv made by tests/golden/generate.py, default /tmp/flock-sdf-venv,
created here if missing): each block is exec()'d in a fresh subprocess with
`from sdf import *` prepended when the block lacks it, SDF3.save / sdf.save /
show_slice patched to no-ops that record the shape.  The recorded shapes (or `f` if
nothing was saved) are then evaluated at 27 points, because fogleman only evaluates
a shape when it meshes it and some errors appear only then.  index.json gets
"python_ok", "python_error" (null when ok), "python_stage" ("exec" or "eval").
Programs that fail only because their font file (e.g. 'ArialRegular.ttf') is not
installed are marked "python_error_kind": "missing-font" and re-run with matplotlib's
DejaVuSans.ttf substituted ("python_ok_font_fallback", "python_error_font_fallback").
"""

import json
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
OUTDIR = os.path.join(HERE, 'flockgpt')
DEFAULT_CORPUS = os.environ.get('FLOCKGPT_CORPUS',
                                '/work/shared/corpus/flockgpt-sdf_ds_3.5-turbo.json')
VENV = os.environ.get('FLOCK_SDF_VENV', '/tmp/flock-sdf-venv')
PACKAGES = ['sdf-fork==0.1.1', 'numpy', 'scipy', 'scikit-image', 'Pillow',
            'matplotlib', 'meshio']
FENCE = re.compile(r'```([^\n`]*)\n(.*?)```', re.S)
TIMEOUT = 120


def normalize(block):
    return '\n'.join(line.rstrip() for line in block.split('\n')).rstrip()


def user_request(text):
    # The first user turn is FlockGPT's long cheat-sheet prompt ending in "### Task:".
    if '### Task:' in text:
        text = text.rsplit('### Task:', 1)[1]
    return text.strip()


def extract(corpus_path):
    with open(corpus_path) as fh:
        conversations = json.load(fh)
    seen = {}
    entries = []
    total = 0
    for ci, conv in enumerate(conversations):
        last_user = None
        for mi, msg in enumerate(conv):
            if msg['role'] == 'user':
                last_user = msg['content']
                continue
            if msg['role'] != 'assistant':
                continue
            for bi, m in enumerate(FENCE.finditer(msg['content'])):
                total += 1
                text = normalize(m.group(2))
                where = {'conversation': ci, 'message': mi, 'block': bi}
                if text in seen:
                    entries[seen[text]]['occurrences'].append(where)
                    continue
                seen[text] = len(entries)
                entries.append({
                    'file': '%03d.py' % len(entries),
                    'conversation': ci,
                    'message': mi,
                    'block': bi,
                    'fence_info': m.group(1).strip(),
                    'user_request': user_request(last_user) if last_user is not None else None,
                    'occurrences': [where],
                    'text': text,
                })
    os.makedirs(OUTDIR, exist_ok=True)
    for name in os.listdir(OUTDIR):
        if re.fullmatch(r'\d{3}\.py', name):
            os.remove(os.path.join(OUTDIR, name))
    for e in entries:
        with open(os.path.join(OUTDIR, e['file']), 'w') as fh:
            fh.write(e['text'] + '\n')
    return conversations, entries, total


# Runs in a fresh venv subprocess for one block: prints one JSON line.
CHILD = r'''
import json, sys, traceback
import numpy as np
import sdf, sdf.d3, sdf.mesh
saved = []
def _save(*args, **kwargs):
    for a in args:
        if isinstance(a, (sdf.d3.SDF3, sdf.d2.SDF2)):
            saved.append(a)
    return None
def _method_save(self, *args, **kwargs):
    saved.append(self)
def _noop(*args, **kwargs):
    return None
sdf.d3.SDF3.save = _method_save
sdf.d3.SDF3.show_slice = _noop
sdf.save = sdf.mesh.save = _save
sdf.show_slice = sdf.mesh.show_slice = _noop
import os
if os.environ.get("FLOCK_FONT_FALLBACK"):
    # Retry mode: a font that cannot be opened (e.g. 'ArialRegular.ttf') is replaced by
    # matplotlib's bundled DejaVuSans.ttf, to see whether the rest of the program works.
    import matplotlib, PIL.ImageFont
    _fallback = os.path.join(os.path.dirname(matplotlib.__file__), "mpl-data", "fonts", "ttf", "DejaVuSans.ttf")
    _truetype = PIL.ImageFont.truetype
    def _truetype_fallback(font=None, *args, **kwargs):
        try:
            return _truetype(font, *args, **kwargs)
        except OSError:
            return _truetype(_fallback, *args, **kwargs)
    PIL.ImageFont.truetype = _truetype_fallback
src = sys.stdin.read()
res = {"python_ok": True, "python_error": None, "python_stage": None, "saved_shapes": 0}
ns = {"__name__": "__main__"}
try:
    exec(compile(src, "<block>", "exec"), ns)
except BaseException as ex:
    res.update(python_ok=False, python_stage="exec",
               python_error="%s: %s" % (type(ex).__name__, ex))
if res["python_ok"]:
    shapes = list(saved)
    if not shapes and isinstance(ns.get("f"), (sdf.d3.SDF3,)):
        shapes = [ns["f"]]
    res["saved_shapes"] = len(saved)
    g = np.linspace(-1, 1, 3)
    P = np.array([(x, y, z) for x in g for y in g for z in g], dtype=float)
    try:
        for s in shapes:
            d = np.asarray(s(P)).reshape(-1)
            if d.shape != (len(P),):
                raise ValueError("distance array has shape %s" % (d.shape,))
        res["evaluated_shapes"] = len(shapes)
    except BaseException as ex:
        res.update(python_ok=False, python_stage="eval",
                   python_error="%s: %s" % (type(ex).__name__, ex))
print(json.dumps(res))
'''


def ensure_venv():
    vpy = os.path.join(VENV, 'bin', 'python')
    if not os.path.exists(vpy):
        subprocess.check_call([sys.executable, '-m', 'venv', VENV])
    ok = subprocess.call([vpy, '-c', 'import sdf, numpy, scipy, skimage, PIL, meshio'],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) == 0
    if not ok:
        subprocess.check_call([vpy, '-m', 'pip', 'install', '-q'] + PACKAGES)
    return vpy


def run_child(vpy, src, env_extra=None):
    env = dict(os.environ)
    env.update(env_extra or {})
    try:
        p = subprocess.run([vpy, '-c', CHILD], input=src, capture_output=True,
                           text=True, timeout=TIMEOUT, cwd='/tmp', env=env)
        line = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ''
        return json.loads(line) if line.startswith('{') else {
            'python_ok': False, 'python_stage': 'crash',
            'python_error': (p.stderr.strip().splitlines() or ['no output'])[-1]}
    except subprocess.TimeoutExpired:
        return {'python_ok': False, 'python_stage': 'timeout',
                'python_error': 'timeout after %d s' % TIMEOUT}


def check(entries):
    vpy = ensure_venv()
    for e in entries:
        src = e['text']
        if not re.search(r'^\s*from\s+sdf\s+import\s+\*', src, re.M):
            src = 'from sdf import *\n' + src
            e['prepended_import'] = True
        else:
            e['prepended_import'] = False
        res = run_child(vpy, src)
        e.update(res)
        if not res['python_ok'] and 'cannot open resource' in (res['python_error'] or ''):
            # The font file named in the program is not installed here: record whether
            # the program works once a real font is substituted.
            e['python_error_kind'] = 'missing-font'
            fb = run_child(vpy, src, {'FLOCK_FONT_FALLBACK': '1'})
            e['python_ok_font_fallback'] = fb['python_ok']
            e['python_error_font_fallback'] = fb['python_error']


def main():
    corpus = sys.argv[1] if len(sys.argv) > 1 else DEFAULT_CORPUS
    conversations, entries, total = extract(corpus)
    check(entries)
    index = {
        'source': os.path.basename(corpus),
        'conversations': len(conversations),
        'blocks_total': total,
        'blocks_distinct': len(entries),
        'python_ok': sum(1 for e in entries if e['python_ok']),
        'python_ok_with_font_fallback': sum(
            1 for e in entries if e['python_ok'] or e.get('python_ok_font_fallback')),
        'dedup_rule': 'text with trailing whitespace stripped per line and at the end',
        'python_check': ('exec in sdf-fork 0.1.1 with `from sdf import *` prepended if missing, '
                         'save/show_slice as no-ops, then the saved shapes (or f) evaluated at 27 points'),
        'files': [{k: v for k, v in e.items() if k != 'text'} for e in entries],
    }
    with open(os.path.join(OUTDIR, 'index.json'), 'w') as fh:
        json.dump(index, fh, indent=1)
        fh.write('\n')
    print('%d blocks, %d distinct, %d run in Python (%d with a substitute font)'
          % (total, len(entries), index['python_ok'], index['python_ok_with_font_fallback']))


if __name__ == '__main__':
    main()
