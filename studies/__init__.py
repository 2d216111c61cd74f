"""The comparison studies, above the LQG design and the controllers: the paper's
Figures 11-16 (:mod:`studies.paper_figures`), the controller comparison and the bound
(:mod:`studies.lqg_compare`), the robustness table (:mod:`studies.robustness`) and the
platform's coupled-against-isolated and circuit studies (:mod:`studies.platform`).
"""
