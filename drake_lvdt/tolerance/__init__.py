"""Component tolerances, temperature coefficients and ageing of the acquisition chain, each
row of the tables with its source."""
