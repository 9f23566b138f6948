(function () {
  var plot = document.getElementById("retime-plot");
  var select = document.getElementById("retime-track");
  var config = {responsive: true, displaylogo: false};
  var shown = 0;
  var plotly = null;
  // plotly.js and each figure are stored deflated in base64 (retime/report/html.py):
  // unpacked when first needed, so the tables show at once.
  function unpack(id) {
    var text = atob(document.getElementById(id).textContent);
    var bytes = new Uint8Array(text.length);
    for (var i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new Response(stream).text();
  }
  // plotly.js runs once, on the first figure; resolves to the page's plot template.
  function loadPlotly() {
    if (!plotly) {
      plotly = unpack("retime-plotly").then(function (js) {
        var script = document.createElement("script");
        script.textContent = js;
        document.head.appendChild(script);
        return JSON.parse(document.getElementById("retime-template").textContent);
      });
    }
    return plotly;
  }
  function show(i) {
    shown = i;
    document.querySelectorAll(".retime-track").forEach(function (el) {
      el.hidden = el.dataset.track !== String(i);
    });
    var source = document.getElementById("retime-figure-" + i);
    var note = document.getElementById("retime-not-drawn");
    var cannot = typeof DecompressionStream === "undefined";
    document.getElementById("retime-cannot-unpack").hidden = !cannot;
    if (!source || cannot) {
      if (window.Plotly) Plotly.purge(plot);
      plot.hidden = true;
      note.hidden = cannot;
      return Promise.resolve(null);
    }
    plot.hidden = false;
    note.hidden = true;
    return Promise.all([loadPlotly(), unpack(source.id)]).then(function (got) {
      if (shown !== i) return null;  // another track was picked meanwhile
      var fig = JSON.parse(got[1]);
      fig.layout.template = got[0];
      return Plotly.react(plot, fig.data, fig.layout, config);
    });
  }
  select.addEventListener("change", function () {
    window.retimeReport.ready = show(Number(select.value));
  });
  window.retimeReport = {show: show, ready: show(0)};
})();
