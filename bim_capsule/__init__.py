"""bim_capsule: boundary-integral solver for deformable capsules in Stokes shear flow.

All quantities are nondimensional (../shared/docs/physics.md): lengths in units of the polar
semi-axis c, time in 1/γ̇, membrane forces in units of the shear modulus G.
"""
__version__ = "0.1.0"
