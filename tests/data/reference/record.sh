#!/bin/sh
# Records the reference outputs of tests/reference.rs with the emtsim binary given as $1.
# They were recorded with the code of commit 5df1eff, before the speed work of issue 12; the test
# checks that every later build gives the same numbers (README "Speed").
set -e
E=${1:?usage: record.sh path/to/emtsim}
cd "$(dirname "$0")"
export RAYON_NUM_THREADS=2
for s in 1 2; do "$E" table3 --json --seed $s > table3_seed$s.json; done
"$E" accuracy --preset b --seed 3 --json --csv accuracy_b_seed3.csv > accuracy_b_seed3.json
"$E" accuracy --preset g --no-noise --json --csv accuracy_g_nonoise.csv > accuracy_g_nonoise.json
"$E" accuracy --layout random2.toml --seed 4 --grid=-200,200,100,-200,200,100,100,400,100 --json --csv accuracy_random2_seed4.csv > accuracy_random2_seed4.json
for l in random1 random2 random3; do
  "$E" forward --layout $l.toml --poses poses.csv --out forward_$l.csv
  "$E" solve --layout $l.toml --voltages forward_$l.csv --init init.csv --out solve_init_$l.csv
done
"$E" forward --layout ../../../presets/b.toml --poses poses.csv --out forward_b.csv
"$E" forward --layout random1.toml --poses poses.csv --noise-dbw -100 --seed 5 --out forward_random1_noise.csv
"$E" solve --layout random1.toml --voltages forward_random1_noise.csv --init init.csv --out solve_init_random1_noise.csv
"$E" forward --layout random1.toml --poses poses40.csv --noise-dbw -100 --seed 6 --out forward40_random1_noise.csv
"$E" solve --layout random1.toml --voltages forward40_random1_noise.csv --out solve_search_random1_noise.csv
"$E" forward --layout ../../../presets/g.toml --poses poses40.csv --out forward40_g.csv
"$E" solve --layout ../../../presets/g.toml --voltages forward40_g.csv --out solve_search_g.csv
