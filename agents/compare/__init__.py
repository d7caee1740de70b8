"""The comparison of planners and learners on the same seeded tasks (``logpush compare``)
and its pictures."""
