"""The report's sections, one module each; every function takes a ``ReportData`` and returns
its HTML (a ``<section>``, or a part of one).

========================  ==============================================================
``summary``               notices (not converged, one take, one bone), the summary cards
``table1``                the paper's Table 1: mean and std of the distance per bone
``heatmap``               the paper's Fig. 9: distance per take and bone
``takes``                 the takes table, the run's settings
``convergence``           DTW cost per DBA iteration, time per stage
``whole_body``            whole-body mode: distance per take
``spread``                the spread around the average in degrees, bones by frames
``feet``                  contact timeline (takes, average, locked) and skating figures
``euler``                 the paper's Figs. 2-7: Euler angles per bone
``images``                key frames (renders)
========================  ==============================================================
"""
