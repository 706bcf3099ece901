"""The SSP system description (SystemStructure.ssd) and parameter sets (parameters/*.ssv), shipped as package data."""
