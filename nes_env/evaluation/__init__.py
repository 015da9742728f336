"""The evaluation protocol: seeded scenario suites, rollouts of any policy object, the
metrics, the evaluation and its report, and the closed-loop bifurcation diagram.

Every policy is flown by the same rules and scored by the task's own reward, so the
numbers of a passive NES, a classical law and a learned agent are comparable.
"""
