(function () {
  var plot = document.getElementById("retime-plot");
  var select = document.getElementById("retime-track");
  var template = JSON.parse(document.getElementById("retime-template").textContent);
  var config = {responsive: true, displaylogo: false};
  function show(i) {
    document.querySelectorAll(".retime-track").forEach(function (el) {
      el.hidden = el.dataset.track !== String(i);
    });
    var source = document.getElementById("retime-figure-" + i);
    var note = document.getElementById("retime-not-drawn");
    if (!source) {
      Plotly.purge(plot);
      plot.hidden = true;
      note.hidden = false;
      return Promise.resolve(null);
    }
    plot.hidden = false;
    note.hidden = true;
    var fig = JSON.parse(source.textContent);
    fig.layout.template = template;
    return Plotly.react(plot, fig.data, fig.layout, config);
  }
  select.addEventListener("change", function () {
    window.retimeReport.ready = show(Number(select.value));
  });
  window.retimeReport = {show: show, ready: show(0)};
})();
