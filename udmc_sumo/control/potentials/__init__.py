"""The artificial potential fields of the paper (Sec. IV-A, eq. 11 ``eq:sum_PFs``) as CasADi
builders, grouped by what they act on: ``lanes`` (F_NR, F_CR, the VPF), ``agents`` (F_VE, F_VC,
F_TTC, F_PD), ``lights`` (F_TL); ``config`` holds their parameters (Table II).

The OCP sums them into its objective (``control.cost``), so all of them are written to suit a
Newton-type NLP solver:

* **C1 everywhere.** Value and first derivative are continuous. Piecewise definitions are built
  from clamps (``fmin``/``fmax``) whose pieces match in value and slope at every breakpoint, never
  from ``if_else`` between branches that disagree (the authors' code jumps at several of them,
  see ``upstream_code_notes.md`` §2).
* **Finite everywhere.** Each singularity of the paper's formulas (``1/q`` at the centre of an
  ellipse, ``1/d`` at a stop line, ``d/v`` at zero closing speed) is guarded, so the solver never
  sees ``inf`` or ``nan`` even at an infeasible iterate.
* **Cheap.** No branches, at most one transcendental call per term besides ``cos``/``sin`` of
  given angles.
"""
