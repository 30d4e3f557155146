"""efgcut: Element-Free Galerkin simulation of orthogonal cutting of fibre composites."""

__version__ = "0.1.0"
