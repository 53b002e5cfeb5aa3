//! Figures (PNG) with plotters.
#![allow(missing_docs)]
pub fn plot_heatmap(){} pub fn plot_series(){} pub fn plot_terrain_3d(){} #[derive(Debug)] pub struct FigureError;
