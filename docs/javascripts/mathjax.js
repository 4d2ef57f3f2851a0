// MathJax typesets what pymdownx.arithmatex (generic) leaves: \( \) inline and \[ \] display,
// inside elements of class "arithmatex" only. Neither mkdocs-material nor pymdown-extensions
// ships MathJax itself, so mkdocs.yml loads it after this file at view time.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true,
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex",
  },
};

// mkdocs-material swaps pages without a reload when navigation.instant is on; typeset each one.
document$.subscribe(() => {
  if (window.MathJax.typesetPromise) {
    MathJax.startup.output.clearCache();
    MathJax.typesetClear();
    MathJax.texReset();
    MathJax.typesetPromise();
  }
});
