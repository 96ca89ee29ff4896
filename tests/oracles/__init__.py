"""Independent implementations the tests compare the library with (not collected as tests)."""
