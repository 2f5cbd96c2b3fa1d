"""Run configuration: RunConfig (one typed, frozen, versioned configuration), the request models
derived from it, the one resolver (defaults + settings + request) and what it builds, and the
sentences a refusal names its field with."""
