"""Ground truth and harnesses for tests and benchmarks (the product never imports this package):
an analytic stand-in subject and a field fitted straight to posed images."""
