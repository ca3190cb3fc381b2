"""The conformance kit behind :mod:`sopta.testing`: one module per interface, one function per
contract sentence of ``_interfaces.py`` (Gymnasium's ``check_env``, scikit-learn's
``check_estimator``). ``_core`` runs the checks and reports every violation."""
