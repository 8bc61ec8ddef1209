#!/usr/bin/env bash
# Mutation testing of mjdob's core with mutmut (docs/TESTING.md). Not part of the default
# test run or CI: it takes minutes per module.
#
#   scripts/mutation.sh                      # the core modules ($ALL), one after another
#   scripts/mutation.sh all                  # the core and the extra modules ($EXTRA)
#   scripts/mutation.sh kernels sweep        # the HVAC kernel (no jit), the sweep layer
#   scripts/mutation.sh observers metrics    # only these
#   MUTATION_DIR=/tmp/mut JOBS=2 scripts/mutation.sh observers
#
# Each module runs in its own scratch copy of the working tree ($MUTATION_DIR/<module>;
# the checkout is never touched), with a [mutmut] section that mutates only that module and
# selects the fast tests that hold it. mutmut then runs, for each mutant, only the selected
# tests that execute the mutated function. The summary (killed / survived / timeout / no
# tests per file) is printed and written to $MUTATION_DIR/<module>/summary.txt; list
# survivors with `cd $MUTATION_DIR/<module> && mutmut results`, show one with
# `mutmut show <name>`.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
out=${MUTATION_DIR:-/tmp/mjdob-mutation}
jobs=${JOBS:-2}

declare -A FILES TESTS
FILES[observers]="mjdob/observers/*"
TESTS[observers]="tests/test_observers.py tests/test_closed_forms.py tests/test_belief_batch.py
tests/test_amb_bdo.py tests/test_custom_components.py tests/test_discrete_observers.py
tests/test_observer_forms_edges.py"
FILES[metrics]="mjdob/metrics.py"
TESTS[metrics]="tests/test_results.py tests/test_metrics_real.py tests/test_metrics_edges.py"
FILES[disturbances]="mjdob/disturbances.py"
TESTS[disturbances]="tests/test_closed_forms.py tests/test_disturbances.py tests/test_disturbance_kinds.py
tests/test_disturbance_edges.py tests/test_state_disturbances.py tests/test_drift.py tests/test_sim.py
tests/test_batch_loop.py"
FILES[controllers]="mjdob/controllers/*"
TESTS[controllers]="tests/test_flatness_closed_forms.py tests/test_ucat_control.py tests/test_boundary.py
tests/test_belief_batch.py tests/test_custom_components.py"
FILES[plants]="mjdob/plants/*"
TESTS[plants]="tests/test_plants_closed_forms.py tests/test_hvac.py tests/test_amb_plant.py tests/test_ucat_plant.py
tests/test_contract.py tests/test_boundary.py tests/test_belief_batch.py tests/test_drift.py
tests/test_state_disturbances.py tests/test_plant_set_params.py"
FILES[sim]="mjdob/sim.py"
TESTS[sim]="tests/test_loop_contract.py tests/test_sim.py tests/test_boundary.py tests/test_batch_loop.py
tests/test_results.py tests/test_sensors_actuators.py tests/test_state_disturbances.py tests/test_drift.py"
# the perturbation layer and the KPIs (not in the issue's core list; run by name or `all`)
FILES[perturbations]="mjdob/sensors.py mjdob/actuators.py mjdob/drift.py"
# (the run_batch-vs-run test is deselected: perturbed members run the generic loop on both
# sides, so it compares the mutated code with itself, and its 27 s would be paid by every
# survivor of every function that builds a scenario)
TESTS[perturbations]="tests/test_sensors_actuators.py tests/test_drift.py tests/test_loop_contract.py
tests/test_scenario.py tests/test_perturbation_edges.py
--deselect=tests/test_sensors_actuators.py::test_run_batch_on_specs_matches_run_per_scenario"
FILES[kpis]="mjdob/kpis.py"
TESTS[kpis]="tests/test_kpis.py tests/test_kpi_edges.py"
# functions not to mutate (in the scratch copy their `def` line gets mutmut's
# `# pragma: no mutate block`; the checkout is not changed): the plants' registration
# runs once at import, before mutmut switches a mutant on, so none of its mutants could
# ever run; the view hooks are lazy imports of mjdob.viz (tested with the viewer,
# tests/test_viz.py)
declare -A SKIP
SKIP[plants]="_register|_view"
# the compiled kernels (mjdob/kernels): mutmut 3 mutates no decorated function and its
# trampolines cannot run inside compiled code, so in the scratch copy the kernels'
# `@numba.njit(...)` lines are deleted (NOJIT) and the run has NUMBA_DISABLE_JIT=1 (ENVS):
# the kernels run as the plain Python source they are compiled from. Only the HVAC kernel
# can: the MuJoCo kernels (ucat.py, amb.py) call mj_step through the numba intrinsics
# `call2` / `as_ptr` of base.py, which raise NotImplementedError without jit, so ucat.py,
# amb.py and those two intrinsic factories (SKIP) are not mutated (docs/TESTING.md).
declare -A ENVS NOJIT
FILES[kernels]="mjdob/kernels/hvac.py mjdob/kernels/driver.py mjdob/kernels/select.py
mjdob/kernels/base.py mjdob/kernels/bindings.py"
# the fast tests of the HVAC kernel (pure Python is ~50x slower than compiled: the paper
# scenarios' kernel-vs-loop checks take 10-19 s each and are left out, as are the U-CAT and
# AMB members of tests/test_batch.py, which need the intrinsics; test_kernel_amb.py and
# test_kernel_ucat.py hold only the MuJoCo kernels)
TESTS[kernels]="tests/test_kernel_bindings.py tests/test_kernel_fork.py tests/test_kernel_selection.py
tests/test_kernel_hvac.py::test_bit_identical_when_the_generic_loop_sums_in_the_kernel_order
tests/test_kernel_hvac.py::test_diverging_member_fails_at_the_generic_tick_and_the_others_finish
tests/test_kernel_hvac.py::test_non_finite_input_fails_like_the_generic_loop
tests/test_kernel_hvac.py::test_small_gain_guard_of_the_flatness_map_matches
tests/test_kernel_hvac.py::test_two_kernel_runs_are_bit_identical
tests/test_kernel_hvac.py::test_every_k_keeps_rows_0_k_2k_and_the_last
tests/test_kernel_hvac.py::test_chunks_and_member_threads_give_the_same_bits
tests/test_kernel_hvac.py::test_a_thread_whose_members_all_fail_leaves_the_others_running
tests/test_kernel_hvac.py::test_supports_only_the_hvac_components
tests/test_batch.py::test_batch_of_one_matches_run[hvac-discrete-60s]
tests/test_batch.py::test_the_batch_path_is_bit_for_bit_deterministic[hvac-paper]
tests/test_batch.py::test_bad_items_are_refused_with_one_line
tests/test_batch.py::test_engine_numpy_runs_a_large_group_in_numpy_lockstep"
# (and `_forget_pool`, base.py's at-fork hook: mutmut's own worker forks run it)
SKIP[kernels]="_make_call2|_make_as_ptr|_forget_pool"
ENVS[kernels]="NUMBA_DISABLE_JIT=1"
NOJIT[kernels]=1
# the sweep layer: expansion, runs.csv, the report, the margins. Only fast tests: under
# mutmut's tracing the resume test took 47 s and the diverging-run test 15 s, paid by every
# surviving mutant of the sweep's run path (tests/test_sweep_edges.py does both on a short
# run); also left out: a sweep row against a plain run (29 s), the one-or-two-processes
# bit check (10 s, spawned workers), the SIGINT tests of test_sweep_interrupt.py (a child
# interpreter, which imports the checkout, not the mutants), the suite files' validation
# of the default and full sizes (2-9 s each: the quick size stays), the paper scenarios
# against their baseline (30 s), the CLI's moved-KPI exit (7 s) and test_robust.py's
# tests on its 38 s quick-suite fixture. TIMEOUT: mutmut's CPU limit is 2 x this x
# (the tests' time + 1 s); its default 15 made each mutant that never ends the margin's
# bisection cost 63 s
FILES[sweep]="mjdob/sweep.py mjdob/margin.py"
TESTS[sweep]="tests/test_sweep.py tests/test_sweep_edges.py tests/test_margin.py tests/test_baselines.py tests/test_baseline_rules.py
tests/test_report_statistics.py tests/test_failed_runs_excluded.py tests/test_thresholds_at_equality.py
tests/test_kpis.py tests/test_robust.py::test_a_bad_plant_or_size_is_one_line
tests/test_robust.py::test_the_requirement_on_rows
tests/test_robust.py::test_every_suite_file_loads_and_every_run_validates[hvac-quick]
tests/test_robust.py::test_every_suite_file_loads_and_every_run_validates[ucat-quick]
tests/test_robust.py::test_every_suite_file_loads_and_every_run_validates[amb-quick]
--deselect=tests/test_sweep.py::test_a_sweep_row_equals_a_plain_run_of_the_same_settings
--deselect=tests/test_sweep.py::test_runs_csv_is_the_same_bits_for_one_or_two_processes
--deselect=tests/test_sweep.py::test_resume_runs_only_what_is_missing_and_gives_the_same_file
--deselect=tests/test_sweep.py::test_a_diverging_run_is_a_failed_row_not_a_lost_sweep
--deselect=tests/test_baselines.py::test_the_paper_scenarios_hold_their_baseline
--deselect=tests/test_baselines.py::test_the_cli_exits_1_and_names_the_moved_kpis
--deselect=tests/test_baselines.py::test_a_planted_gain_change_is_caught_and_named"
declare -A TIMEOUT
TIMEOUT[sweep]=5
# the stored baselines (baselines.py), apart: 740 mutants, and its check runs the paper
# scenarios (test_a_planted_gain_change_is_caught_and_named: a mutant that runs every
# registered scenario instead is killed only by mutmut's CPU limit, ~15 s each)
FILES[baselines]="mjdob/baselines.py"
TESTS[baselines]="tests/test_baselines.py tests/test_baseline_rules.py
--deselect=tests/test_baselines.py::test_the_paper_scenarios_hold_their_baseline
--deselect=tests/test_baselines.py::test_the_cli_exits_1_and_names_the_moved_kpis"
ALL="observers metrics disturbances controllers plants sim"
EXTRA="perturbations kpis kernels sweep baselines"

command -v mutmut >/dev/null || { echo "mutation.sh: mutmut is not installed (pip install mutmut)" >&2; exit 2; }
modules=${*:-$ALL}
[[ "$modules" == all ]] && modules="$ALL $EXTRA"
for m in $modules; do
  [[ -n "${FILES[$m]:-}" ]] || { echo "unknown module $m (one of: $ALL $EXTRA, or all)" >&2; exit 2; }
  work=$out/$m
  rm -rf "$work" && mkdir -p "$work"
  (cd "$repo" && git ls-files -co --exclude-standard -- mjdob tests xml_models scripts pyproject.toml \
     | tar -cf - -T -) | tar -xf - -C "$work"
  if [[ -n "${SKIP[$m]:-}" ]]; then
    (cd "$work" && sed -i -E "s/^(def (${SKIP[$m]})\(.*:)$/\1  # pragma: no mutate block/" ${FILES[$m]})
  fi
  if [[ -n "${NOJIT[$m]:-}" ]]; then
    (cd "$work" && sed -i -E '/^@(numba\.)?njit(\(.*\))?$/d' ${FILES[$m]})
  fi
  {
    echo "[mutmut]"
    echo "source_paths = mjdob"
    echo "only_mutate ="
    for f in ${FILES[$m]}; do echo "    $f"; done
    printf "also_copy =\n    xml_models\n    scripts\n"
    [[ -z "${TIMEOUT[$m]:-}" ]] || echo "timeout_multiplier = ${TIMEOUT[$m]}"
    echo "pytest_add_cli_args_test_selection ="
    for t in ${TESTS[$m]}; do echo "    $t"; done
  } > "$work/setup.cfg"
  echo "== $m: mutating ${FILES[$m]} against ${TESTS[$m]//$'\n'/ }"
  # wall and CPU seconds (user + sys of mutmut and its workers): on a shared machine the
  # CPU time over 2 cores is what the run would take alone on 2 cores
  TIMEFORMAT="%R %U %S"
  { time (cd "$work" && env ${ENVS[$m]:-} mutmut run --max-children "$jobs" > run.log 2>&1 || true) ; } 2> "$work/time.txt"
  read -r wall usr sys_ < "$work/time.txt"
  secs="${wall%.*} s wall, $(python3 -c "print(round($usr + $sys_))") s CPU"
  (cd "$work" && mutmut results --all true > results.txt 2>&1) || true
  python3 - "$work" "$m" "$secs" <<'PY' | tee "$work/summary.txt"
import collections, re, sys
work, module, secs = sys.argv[1], sys.argv[2], sys.argv[3]
counts = collections.defaultdict(collections.Counter)
for line in open(f"{work}/results.txt"):
    m = re.match(r"\s*(mjdob\.[\w.]+?)\.x\w*__mutmut_\d+: (.+)", line)
    if m:
        counts[m.group(1).rsplit(".", 1)[0] if "ǁ" in m.group(1) else m.group(1)][m.group(2).strip()] += 1
total = collections.Counter()
for f, c in sorted(counts.items()):
    total.update(c)
    print(f"{module:13s} {f:40s} " + ", ".join(f"{k} {v}" for k, v in sorted(c.items())))
print(f"{module:13s} {'TOTAL':40s} " + ", ".join(f"{k} {v}" for k, v in sorted(total.items()))
      + f"   ({secs})")
PY
done
