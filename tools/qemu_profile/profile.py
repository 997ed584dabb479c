#!/usr/bin/env python3
"""Where the firmware's instructions go under QEMU.

Counts every executed instruction from a QEMU `-d in_asm,exec,nochain` log (each translation
block's instructions, once per execution of the block) and attributes them to functions with
`arm-none-eabi-addr2line -i` (so code inlined into a function is also counted under the inlined
function): innermost function, inclusive over the inline chain, outermost (real) function, source
line, and the call sites of the mem* helpers.

    # a wrapper that adds the log to QEMU's arguments, first on PATH:
    mkdir -p /tmp/qp && printf '#!/bin/sh\nexec /usr/bin/qemu-system-arm "$@" -d in_asm,exec,nochain -D /tmp/qp/qemu.$$.log\n' > /tmp/qp/qemu-system-arm
    chmod +x /tmp/qp/qemu-system-arm
    PATH=/tmp/qp:$PATH cargo test -p qemu-link --release --test qemu_session -- the_image_serves
    python3 tools/qemu_profile/profile.py /tmp/qp/qemu.PID.log firmware/mcu/target/thumbv7em-none-eabihf/release/firmware 40

The log of one boot (Hello, Config, 60 ticks) is about 1.4 GB. Counts include the stack
painting and the UART between ticks; read the planner's functions for the tick. Needs
arm-none-eabi-binutils (Debian: binutils-arm-none-eabi).
"""
import sys, re, subprocess, collections
log, elf = sys.argv[1], sys.argv[2]
top = int(sys.argv[3]) if len(sys.argv) > 3 else 40
tbs = {}
counts = collections.Counter()
cur = None
pcs = []
re_ins = re.compile(r'^0x([0-9a-f]{8}):')
re_tr = re.compile(r'^Trace \d+: (0x[0-9a-f]+) \[[0-9a-f]+/([0-9a-f]+)/')
with open(log, 'r', errors='replace') as f:
    inblock = False
    for line in f:
        if line.startswith('IN:'):
            inblock = True; pcs = []; continue
        if inblock:
            m = re_ins.match(line)
            if m:
                pcs.append(int(m.group(1), 16)); continue
            if line.startswith('Trace'):
                inblock = False
                m = re_tr.match(line)
                tbs[(m.group(1), m.group(2))] = pcs
                for p in pcs: counts[p] += 1
            continue
        if line.startswith('Trace'):
            m = re_tr.match(line)
            for p in tbs.get((m.group(1), m.group(2)), ()): counts[p] += 1
total = sum(counts.values())
addrs = sorted(counts)
out = subprocess.run(['arm-none-eabi-addr2line', '-e', elf, '-f', '-i', '-C', '-a'] + [hex(a) for a in addrs],
                     capture_output=True, text=True).stdout.splitlines()
chains = {}
i = 0
cur = None
while i < len(out):
    l = out[i]
    if l.startswith('0x') and len(l) == 10:
        cur = int(l, 16); chains[cur] = []; i += 1; continue
    fn, loc = out[i], out[i+1]; i += 2
    chains[cur].append((fn, loc))
selfc = collections.Counter(); incl = collections.Counter(); lines = collections.Counter()
outer = collections.Counter()
def short(fn):
    fn = re.sub(r'<[^<>]*>', '', fn); fn = re.sub(r'<[^<>]*>', '', fn); return fn[:110]
for a, c in counts.items():
    ch = chains.get(a, [('?', '?')])
    selfc[short(ch[0][0])] += c
    loc = ch[0][1].split('/')[-1]
    lines[short(ch[0][0]) + ' @ ' + loc] += c
    outer[short(ch[-1][0])] += c
    seen = set()
    for fn, _ in ch:
        s = short(fn)
        if s not in seen: incl[s] += c; seen.add(s)
print(f'total instructions {total}')
for title, cnt in [('self (innermost inlined function)', selfc), ('inclusive (over inline chain, not calls)', incl), ('by real (outermost) function', outer), ('lines', lines)]:
    print(f'\n== {title}')
    for k, v in cnt.most_common(top): print(f'{v:12d} {100*v/total:6.2f}%  {k}')

# call sites of mem* helpers: executions per site, with the inline chain of the site
import re as _re
dis = subprocess.run(['arm-none-eabi-objdump', '-d', elf], capture_output=True, text=True).stdout
sites = []
for l in dis.splitlines():
    m = _re.match(r'^\s+([0-9a-f]+):.*\tbl\s+[0-9a-f]+ <(__aeabi_mem\w+|memcpy|memset|memmove|compiler_builtins[^>]*mem[^>]*)>', l)
    if m:
        a = int(m.group(1), 16)
        if counts.get(a): sites.append((counts[a], a, m.group(2)))
sites.sort(reverse=True)
out2 = subprocess.run(['arm-none-eabi-addr2line', '-e', elf, '-i', '-C', '-f'] + [hex(a) for _, a, _ in sites[:15]], capture_output=True, text=True).stdout.splitlines()
print('\n== mem* call sites (executions)')
for c, a, f in sites[:15]:
    print(c, hex(a), f)
r = subprocess.run(['arm-none-eabi-addr2line', '-e', elf, '-i', '-C', '-f', '-s'] + [hex(a) for _, a, _ in sites[:8]], capture_output=True, text=True).stdout
print(r)
