"""Solvers: pluggable sparse direct backends."""

from .linear import BACKENDS, Factorization, available_backends, factorize, resolve_backend, solve

__all__ = ["BACKENDS", "Factorization", "available_backends", "factorize", "resolve_backend", "solve"]
