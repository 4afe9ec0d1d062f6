"""Infrastructure that every layer may use and that knows nothing of quadrotors.

* :mod:`slung.infra.untrusted`: reading user-supplied text and numbers with bounds, every error
  a :class:`~slung.errors.ValidationError` naming its field;
* :mod:`slung.infra.atomic`: files written to a temporary name and renamed (no torn files);
* :mod:`slung.infra.console`: what every ``slung`` command shares (the ``KEY=VALUE`` parser,
  errors as exit statuses);
* :mod:`slung.infra.resources`: where the shipped scenarios and policies live;
* :mod:`slung.infra.subprocesses`: worker processes that do not outlive their parent;
* :mod:`slung.infra.gl_backend`: MuJoCo's OpenGL back-end, chosen in one place;
* :mod:`slung.infra._reduce`: fast min / max over a short last axis (the batched environments);
* :mod:`slung.infra.moved`: the old import paths of modules that moved into subpackages.

Nothing is imported here, so that importing one of these modules stays light.
"""
