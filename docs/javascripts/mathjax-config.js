// MathJax for pymdownx.arithmatex (generic mode): typeset only what arithmatex marked,
// again after each page change of the Material theme.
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
  svg: { fontCache: "global" },
};

// MathJax typesets the first page by itself; this re-typesets a page the theme swapped in
// without a reload (navigation.instant), once MathJax has started.
let firstPage = true;
document$.subscribe(() => {
  if (firstPage || !window.MathJax || !MathJax.startup || !MathJax.startup.promise) {
    firstPage = false;
    return;
  }
  MathJax.startup.promise.then(() => {
    const output = MathJax.startup.output;
    if (output.clearFontCache) output.clearFontCache();  // SVG output
    if (output.clearCache) output.clearCache();  // CHTML output
    MathJax.typesetClear();
    MathJax.texReset();
    return MathJax.typesetPromise();
  });
});
