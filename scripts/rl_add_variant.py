"""Adds the `variant` column to an `rfx rl compare`/`attack` CSV written before it had one.

    python scripts/rl_add_variant.py FILE ALGORITHM=VARIANT [ALGORITHM=VARIANT ...]

Each row of ALGORITHM gets VARIANT (the label `RlConfig::variant` gives the settings the
file was run with, e.g. `a-ppo=adaptive-kl w1 pgd10`). `rfx rl summarize` reads old CSVs
without it (variant `?`); this gives their rows their own groups. The file is rewritten.
"""

import sys

V1 = "env,algorithm,seed,train_epsilon,train_p_attack,epsilon,attack,p_attack,mean,std,returns"


def main(argv):
    path, mapping = argv[0], dict(kv.split("=", 1) for kv in argv[1:])
    lines = open(path).read().splitlines()
    if lines[0] != V1:
        sys.exit(f"{path}: header {lines[0]!r}; expected the header without `variant`: {V1}")
    out = ["env,algorithm,variant," + V1.split(",", 2)[2]]
    for line in lines[1:]:
        if line.strip():
            f = line.split(",")
            if f[1] not in mapping:
                sys.exit(f"{path}: no variant given for algorithm {f[1]!r}")
            out.append(",".join(f[:2] + [mapping[f[1]]] + f[2:]))
    open(path, "w").write("\n".join(out) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
