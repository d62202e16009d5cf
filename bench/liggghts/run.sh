#!/usr/bin/env bash
# The shared DEM benchmark in LIGGGHTS (Debian's `liggghts` 3.8.0) and in sandpack, one
# thread each, interleaved ROUNDS times so that both see the same machine (BENCHMARKS.md §1).
# Not part of CI.
#
#   bash bench/liggghts/run.sh [work-folder] [rounds]
#
# SANDPACK_BENCH names sandpack's benchmark binary (default: target/release/examples/bench_dem,
# built by `cargo build --release -p sandpack-dem --example bench_dem`).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
work="${1:-$root/target/liggghts-check}"
rounds="${2:-3}"
bench="${SANDPACK_BENCH:-$root/target/release/examples/bench_dem}"
sandpack="${SANDPACK:-$root/target/release/sandpack}"
mkdir -p "$work"

# The seed pack as a LIGGGHTS data file: two atom types (grains, walls) and a domain larger
# than the walls, which are meshes (LIGGGHTS's primitive planes cannot move).
if [ ! -f "$work/seed.data" ]; then
    gunzip -c "$root/bench/seed_pack.txt.gz" > "$work/seed_pack.txt"
    "$sandpack" convert "$work/seed_pack.txt" "$work/seed-1type.data" --to lammps-data --force
    sed -e 's/^1 atom types/2 atom types/' \
        -e 's/^.* xlo xhi$/-6e-3 6e-3 xlo xhi/' \
        -e 's/^.* ylo yhi$/-6e-3 6e-3 ylo yhi/' \
        -e 's/^.* zlo zhi$/-9e-3 9e-3 zlo zhi/' "$work/seed-1type.data" > "$work/seed.data"
    python3 "$here/make_walls.py" "$work/walls"
fi

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
for i in $(seq "$rounds"); do
    out=$( (cd "$work" && liggghts -in "$here/bench.in" -var data seed.data -var walls walls -log none) )
    loop=$(sed -n 's/^Loop time of \([0-9.e+-]*\) on.*/\1/p' <<<"$out")
    res=$(grep LIGGGHTS_RESULT <<<"$out")
    python3 -c "import sys; t=float(sys.argv[1]); print(f'round {sys.argv[2]} liggghts: 1000 steps in {t:.3f} s = {21459e3/t:.3e} particle-steps/s; {sys.argv[3]}')" \
        "$loop" "$i" "${res#LIGGGHTS_RESULT }"
    "$bench" "$work/seed_pack.txt" 1000 1 | sed -n "s/^threads 1:/round $i sandpack 1 thread:/p; s/^  contacts/round $i sandpack          contacts/p"
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
