"""Optional integrations with other stacks: :mod:`mininav.control` (python-control) and
:mod:`mininav.gym` (Gymnasium).  Each imports its package only when it is imported itself."""
