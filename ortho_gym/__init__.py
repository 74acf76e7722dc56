"""ortho-gym: contact-rich robot force-control benchmarks with orthogonalization-principle baselines."""

__version__ = "0.1.0"
