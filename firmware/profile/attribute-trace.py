#!/usr/bin/env python3
"""Attributes the instructions of a QEMU trace of qemu_replay to estimator parts.

Usage (see firmware/README.md, "Profiling"):
    qemu-run.sh <elf> -d in_asm,exec,nochain -D trace.log     # a short replay
    firmware/profile/attribute-trace.py <elf> trace.log <steps>

Each executed translation block (`Trace` line) is weighted by its instruction count (from
the `IN:` listing) and attributed, via arm-none-eabi-addr2line -i -f, to the innermost
(inlined) function of the estimator, to the generated model
kernels, to libm trig (with its soft-float f64 helpers), or to the rest. Prints
instructions per step per category.
"""
import pickle,subprocess,collections,sys,bisect
elf=sys.argv[1]; log=sys.argv[2]; steps=int(sys.argv[3])
tb={};hist=collections.Counter();cur=None;cnt=0
with open(log) as f:
    for line in f:
        if line.startswith('Trace'):
            hist[int(line.split('[')[1].split('/')[1],16)]+=1
        elif line.startswith('IN:'): cur=None;cnt=0
        elif line.startswith('0x') and ':' in line[:12]:
            a=int(line.split(':')[0],16)
            if cur is None: cur=a
            cnt+=1; tb[cur]=cnt
        else: cur=None
ins={p:n*tb.get(p,0) for p,n in hist.items()}
pcs=sorted(p for p in ins if ins[p]>0)
out=subprocess.run(['arm-none-eabi-addr2line','-a','-i','-f','-C','-e',elf]+[hex(p) for p in pcs],capture_output=True,text=True).stdout.split('\n')
frames={};c=None
for l in out:
    if l.startswith('0x'): c=int(l,16);frames[c]=[]
    elif l.strip(): frames[c].append(l.strip())
NAMES={
    'gate': 'filter: gate / NIS (S = H Pbar H^T per block)',
    'update': 'filter: update (information accumulation H^T W H, gradient, prior)',
    'predict_once': 'filter: predict (covariance propagation A P A^T)',
    'block_jacobian': 'filter: block_jacobian',
    'cost_at_trial': 'filter: cost_at_trial (line search)',
    'cholesky_solve': 'linalg: cholesky_solve (inverses: one solve per column)',
    'cholesky_in_place': 'linalg: cholesky factor',
    'factor_equilibrated': 'linalg: equilibration',
    'inverse_equilibrated': 'linalg: equilibration',
}
def cat(fr):
    pairs=list(zip(fr[0::2],fr[1::2]))
    funcs=' '.join(f for f,_ in pairs)
    if 'libm::' in funcs or 'compiler_builtins::float' in funcs or '__aeabi_d' in funcs: return 'trig (libm sinf/cosf incl. soft f64)'
    if 'replay_model::derivatives' in funcs: return 'model: derivatives kernel (generated)'
    if 'replay_model::' in funcs: return 'model: fd/sensors kernels (generated)'
    for f,loc in pairs:
        if f.startswith('dynamocap_estimator::'):
            short=f.split('::')[-1]
            return NAMES.get(short, 'estimator: ' + f.replace('dynamocap_estimator::',''))
        if 'dynamocap_firmware::rt::' in f: return 'firmware: stack painting (outside windows)'
    if 'memcpy' in funcs or 'memclr' in funcs or 'memset' in funcs: return 'memcpy/memset'
    if 'fmt' in funcs or 'semihosting' in funcs: return 'printing (outside windows)'
    return 'other (firmware loop, hub, drivers, link)'
by=collections.Counter()
for p in pcs: by[cat(frames.get(p,[]))]+=ins[p]
tot=sum(by.values())
skip=('outside' )
inside=sum(n for k,n in by.items() if 'outside' not in k and 'other' not in k)
for k,n in by.most_common():
    print(f'{n/steps:10.0f} /step {100*n/inside:5.1f}%  {k}')
print(f'{inside/steps:10.0f} /step estimator total (excl. painting, printing, loop)')
