"""Ecos's fixed-step algorithm, written out on triwheel's in-process components.

The executable form of the semantics docs/portability.md describes (read from
Ecos's src/ecos/simulation.cpp and algorithm/fixed_step_algorithm.cpp, ecospy 0.7.2):

- init: every instance enters initialisation; n times (n = number of instances) all
  inputs are set from the connections and all outputs read; then once more after
  exitInitializationMode;
- each base step k (time t, accumulated as t += h like Ecos does): every instance with
  k % n_i == 0 sets its inputs, steps from t by n_i h and its outputs are read; then
  EVERY connection is transferred and EVERY instance gets its inputs set and its
  outputs read, whether it stepped or not.

So a slow FMU's end-of-step outputs reach the others one base step after it steps, and a
direct-feedthrough FMU's outputs follow its inputs at every base step (pythonfmu FMUs
evaluate outputs on fmi2GetReal from the inputs last set).
"""

from triwheel.study.section_v.models import in_process_slave


def run_ecos_schedule(system, n_ticks: int, every: int, observe) -> None:
    """Run ``n_ticks`` base steps; ``observe(k, t, {component: outputs})`` after every ``every``-th."""
    names = [c.name for c in system.components]
    slaves = {c.name: in_process_slave(c) for c in system.components}
    factors = system.step_factors()
    feeds = {n: [] for n in names}
    for c in system.connections:
        feeds[c.end_component].append((c.end_variable, c.start_component, c.start_variable))
    for n in names:
        slaves[n].bind([v for v, _, _ in feeds[n]], list(slaves[n].output_names))
    pos = {n: {v: i for i, v in enumerate(slaves[n].output_names)} for n in names}
    h, t = system.base_step, system.start_time
    for n in names:
        slaves[n].initialize(t)
    out = {n: slaves[n].get_outputs() for n in names}

    def transfer_set_get():
        inputs = {n: [out[s][pos[s][v]] for _, s, v in feeds[n]] for n in names}
        for n in names:
            slaves[n].set_inputs(inputs[n])
            out[n] = slaves[n].get_outputs()

    for _ in range(len(names) + 1):
        transfer_set_get()
    for k in range(n_ticks):
        for n in names:
            if k % factors[n] == 0:
                slaves[n].do_step(t, factors[n] * h)
                out[n] = slaves[n].get_outputs()
        transfer_set_get()
        t = t + h
        if (k + 1) % every == 0:
            observe(k + 1, t, out)
