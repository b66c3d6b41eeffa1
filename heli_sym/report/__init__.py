"""heli_sym.report: the verification report (``heli-sym report``) and the derivation pages (``heli-sym derive``).

Modules
-------
=====================  ===================================================================
``build``              :func:`~heli_sym.report.build.build_report`: section order, running the
                       sections, rendering the page (``templates/report.html.j2``), installing
``outline``            section ids and titles in page order
``context``            the build context (inputs, memoised shared computations), section errors
``sections``           one module per section: its data and HTML
``verdicts``           the one verdict model (paper / heli-sym) computed from the sections' data
``findings``           the findings of Tables 1-2 with measured causes (counterfactual runs)
``reproduction``       the reproduction study's section data (its quick space; attribution of each finding)
``provenance``         commit, versions, date; wall-clock timings kept apart from the data
``constants``          paper conventions and the report's thresholds
``markup``             HTML helpers (escaping, numbers, tables, badges)
``markdown_html``      Markdown (markdown-it-py + dollarmath) and LaTeX (latex2mathml) to HTML + MathML
``jsonable``           plain JSON values of the data
``derivations``        the Markdown pages of ``derivations/`` and the LaTeX of a derived formula
``cache``              sections cached on disk by a content hash of their inputs
``figures``            the one writer of a report figure (PNG and SVG beside the report, the PNG embedded)
=====================  ===================================================================
"""

__all__: list[str] = []
