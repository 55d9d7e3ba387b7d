"""The offline HTML pages: avatar/<subject>/index.html (viewer, views, figures, files) and results/index.html."""
