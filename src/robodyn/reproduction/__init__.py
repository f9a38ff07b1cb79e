"""The paper's reproduction, an application above the library (which never imports it):
``robodyn reproduce`` and its report.

:mod:`.reproduce` runs the paper's part (simulate, train over seeds, Table 2 beside the
floors) and :mod:`.beyond` the second part (excitation, the rigid-body model, every kind
under every protocol); :mod:`.report`, :mod:`.report_beyond`, :mod:`.report_format` and
:mod:`.report_captions` write ``report.md``; :mod:`.report_plots` and
:mod:`.report_beyond_figures` draw the figures (also those of ``evaluate --plot`` and
``predict --torque --plot``); :mod:`.provenance` records the environment and the commit;
:mod:`.stages` prints the stage lines of a long run.
"""
