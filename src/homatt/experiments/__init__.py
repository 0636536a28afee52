"""Named studies built on homatt: the paper's Section 5 (:mod:`homatt.experiments.paper`)."""
