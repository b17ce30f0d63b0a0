"""Which runs the reproduction makes: every scenario on every model, plus the diagnosis.

Models and hip springs (K in N·m/rad):

- base scenarios: ``thesis-case1``, ``thesis-case2``, ``subject-rods``,
  ``subject-prisms``, no hip element;
- elastic scenarios, thesis constants: K = 2.0 (Table 5.8). The LQR is designed,
  and the linear system built, on the thesis's linearization (hip_spring='thesis',
  Maple D2 / Matlab B1). The nonlinear plant runs twice: with the same 'thesis'
  form (the equations as the thesis states them) and with 'thesis-simulink' (the
  blocks Annex B2 prints, which the thesis's figures were simulated with);
- elastic scenarios, first principles: the same K as a physical hip spring;
- diagnosis of §5.2.1 (thesis constants, nonlinear, LQR designed on the 'thesis'
  form): every plant form ('thesis', 'thesis-simulink', 'physical') with K = 2.0
  and with Annex B1's K = 2.7, from the four elastic nonlinear initial conditions.
"""

from __future__ import annotations

from .runs import RunSpec
from .scenarios import (ELASTIC_STIFFNESS, ELASTIC_STIFFNESS_SCRIPT, FIRST_PRINCIPLES_MODELS,
                        SCENARIOS, THESIS_MODELS, TORQUE_DISTURBANCE)

__all__ = ["plan_scenario_runs", "plan_diagnosis_runs", "DIAGNOSIS_SCENARIOS", "SPRING_VARIANTS",
           "variant_label"]

#: Plant variants of the thesis's elastic nonlinear runs in the main table.
SPRING_VARIANTS = (("thesis", "Maple/Matlab sign"), ("thesis-simulink", "Simulink sign"))
#: Elastic nonlinear scenarios the diagnosis re-runs.
DIAGNOSIS_SCENARIOS = ("5.23", "5.24", "5.2.1", "5.25–5.26")
_FORM_LABEL = {"thesis": "Maple/Matlab sign", "thesis-simulink": "Simulink sign",
               "physical": "physical spring"}


def variant_label(form, stiffness):
    """'Simulink sign, K = 2.7' etc."""
    return f"{_FORM_LABEL[form]}, K = {stiffness:g}"


def _runs_for(sc, model, system):
    common = dict(scenario=sc.id, model=model, system=system, x0=sc.x0, controller=sc.controller,
                  t_final=sc.t_final)
    if sc.kind == "disturbance":
        common["torque_step"] = (TORQUE_DISTURBANCE["amplitude"], TORQUE_DISTURBANCE["start"])
    if sc.family == "base":
        return [RunSpec(**common)]
    K = ELASTIC_STIFFNESS
    if model in FIRST_PRINCIPLES_MODELS:
        return [RunSpec(**common, stiffness=K, plant_spring="physical", design_spring="physical")]
    if system == "linear":
        return [RunSpec(**common, stiffness=K, plant_spring="thesis", design_spring="thesis")]
    return [RunSpec(**common, stiffness=K, plant_spring=form, design_spring="thesis",
                    variant=label if form != "thesis" else "")
            for form, label in SPRING_VARIANTS]


def plan_scenario_runs(scenarios=SCENARIOS, models=THESIS_MODELS + FIRST_PRINCIPLES_MODELS):
    """RunSpecs of the scenario table (one per scenario x model x system x plant variant)."""
    runs = []
    for sc in scenarios:
        for model in models:
            for system in sc.systems:
                runs += _runs_for(sc, model, system)
    return runs


def plan_diagnosis_runs(models=THESIS_MODELS, scenarios=SCENARIOS):
    """RunSpecs of the §5.2.1 diagnosis (thesis constants; see the module docstring)."""
    by_id = {s.id: s for s in scenarios}
    runs = []
    for sid in DIAGNOSIS_SCENARIOS:
        if sid not in by_id:
            continue
        sc = by_id[sid]
        for model in models:
            for K in (ELASTIC_STIFFNESS, ELASTIC_STIFFNESS_SCRIPT):
                for form in ("thesis", "thesis-simulink", "physical"):
                    runs.append(RunSpec(scenario=f"diag-{sid}", model=model, system="nonlinear",
                                        x0=sc.x0, stiffness=K, plant_spring=form,
                                        design_spring="thesis", t_final=sc.t_final,
                                        variant=variant_label(form, K)))
    return runs
