"""Independent reference solutions used by the tests (not part of the railvib package)."""
