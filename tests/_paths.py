"""Where things are, for tests at any depth under ``tests/``: the checkout's root and the tests folder."""

import os

TESTS = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(TESTS)
