"""The control laws and their numerics: FT-SDRE, the two inner-loop laws, the delayed observer, the
admittance outer loop."""
