//! PNG pictures of terrains and scans (filled in by the render work).
