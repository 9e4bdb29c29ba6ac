"""bench: sweeps, metrics and reports over compiled trees and randomized worlds."""
