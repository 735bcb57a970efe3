"""Reduced models written independently of the coupled solver, for its verification."""
