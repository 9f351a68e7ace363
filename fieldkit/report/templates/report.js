/* fieldkit HTML report: draws the charts (Plotly), sorts and filters tables, opens the run
   panel a link points at. No network, no storage; everything works from file://. */
(function () {
  "use strict";

  var CONFIG = {
    responsive: true,
    displaylogo: false,
    modeBarButtonsToRemove: ["select2d", "lasso2d"]
  };

  function draw(div) {
    if (div.getAttribute("data-drawn") || typeof Plotly === "undefined") {
      return;
    }
    var src = document.getElementById(div.getAttribute("data-chart"));
    if (!src) {
      return;
    }
    div.setAttribute("data-drawn", "pending");
    var fig = JSON.parse(src.textContent);
    /* responsive charts fill their box: the box takes the chart's height, the page's width */
    div.style.height = (fig.layout.height || 450) + "px";
    Plotly.newPlot(div, fig.data, fig.layout, CONFIG).then(function () {
      div.setAttribute("data-drawn", "yes");
      var box = div.closest("figure");
      if (box) {
        box.classList.add("drawn");
      }
    });
  }

  /* --- tables: numeric-aware sort on header click, a filter box per table --- */

  function cellText(row, col) {
    var c = row.cells[col];
    return c ? c.textContent.trim() : "";
  }

  function asNumber(s) {
    if (s === "" || s === "-" || s.toLowerCase() === "nan") {
      return null;
    }
    var t = s.replace(/\s*%$/, "");
    if (!/^[-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?$/i.test(t)) {
      return NaN;
    }
    return Number(t);
  }

  function sortTable(table, col, th) {
    var body = table.tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    var dir = th.getAttribute("aria-sort") === "ascending" ? "descending" : "ascending";
    var sign = dir === "ascending" ? 1 : -1;
    var vals = rows.map(function (r) { return asNumber(cellText(r, col)); });
    var numeric = vals.every(function (v) { return v === null || !isNaN(v); }) &&
      vals.some(function (v) { return v !== null; });
    var keyed = rows.map(function (r, i) {
      return { row: r, i: i, num: vals[i], text: cellText(r, col) };
    });
    keyed.sort(function (a, b) {
      var ma = numeric ? a.num === null : a.text === "" || a.text === "-";
      var mb = numeric ? b.num === null : b.text === "" || b.text === "-";
      if (ma || mb) {
        return ma === mb ? a.i - b.i : (ma ? 1 : -1);  /* missing values last */
      }
      var d = numeric ? a.num - b.num :
        a.text.localeCompare(b.text, undefined, { numeric: true, sensitivity: "base" });
      return d !== 0 ? sign * d : a.i - b.i;
    });
    keyed.forEach(function (k) { body.appendChild(k.row); });
    Array.prototype.forEach.call(th.parentNode.cells, function (h) {
      h.setAttribute("aria-sort", h === th ? dir : "none");
    });
  }

  function filterTable(table, query, count) {
    var q = query.trim().toLowerCase();
    var rows = table.tBodies[0].rows;
    var shown = 0;
    Array.prototype.forEach.call(rows, function (r) {
      var hit = q === "" || r.textContent.toLowerCase().indexOf(q) >= 0;
      r.hidden = !hit;
      shown += hit ? 1 : 0;
    });
    count.textContent = shown + " of " + rows.length + " rows";
  }

  function headerRow(table) {
    /* the header row whose cells line up one to one with the body's cells */
    if (!table.tHead || !table.tBodies.length || !table.tBodies[0].rows.length) {
      return null;
    }
    var n = table.tBodies[0].rows[0].cells.length;
    var hr = table.tHead.rows;
    for (var i = 0; i < hr.length; i++) {
      var ok = hr[i].cells.length === n && Array.prototype.every.call(hr[i].cells, function (c) {
        return c.colSpan === 1 && c.rowSpan === 1;
      });
      if (ok && hr.length === 1) {
        return hr[i];
      }
    }
    return null;
  }

  function setUpTable(block) {
    var table = block.querySelector("table");
    var hr = table ? headerRow(table) : null;
    if (!hr) {
      return;
    }
    Array.prototype.forEach.call(hr.cells, function (th, col) {
      var b = document.createElement("button");
      b.type = "button";
      b.className = "sort";
      b.title = "Sort by this column";
      while (th.firstChild) {
        b.appendChild(th.firstChild);
      }
      th.appendChild(b);
      th.setAttribute("aria-sort", "none");
      b.addEventListener("click", function () { sortTable(table, col, th); });
    });
    var tools = document.createElement("div");
    tools.className = "table-tools";
    var input = document.createElement("input");
    input.type = "search";
    input.className = "table-filter";
    input.placeholder = "Filter rows";
    var title = block.querySelector("h3");
    input.setAttribute("aria-label", "Filter the rows of " + (title ? title.textContent : "the table"));
    var count = document.createElement("span");
    count.className = "count";
    count.setAttribute("aria-live", "polite");
    tools.appendChild(input);
    tools.appendChild(count);
    var scroll = block.querySelector(".table-scroll");
    block.insertBefore(tools, scroll || table);
    filterTable(table, "", count);
    input.addEventListener("input", function () { filterTable(table, input.value, count); });
  }

  /* --- run panels: open on #run-... navigation, draw the chart when opened --- */

  function openFromHash() {
    var id = decodeURIComponent(location.hash.slice(1));
    var el = id ? document.getElementById(id) : null;
    if (el && el.tagName === "DETAILS") {
      el.open = true;
      el.scrollIntoView();
    }
  }

  function start() {
    Array.prototype.forEach.call(document.querySelectorAll(".table-block"), setUpTable);
    Array.prototype.forEach.call(document.querySelectorAll("figure .chart[data-chart]"), draw);
    Array.prototype.forEach.call(document.querySelectorAll("details.run-panel"), function (d) {
      d.addEventListener("toggle", function () {
        if (d.open) {
          var c = d.querySelector(".chart[data-chart]");
          if (c) {
            draw(c);
          }
        }
      });
    });
    document.addEventListener("click", function (ev) {
      var a = ev.target.closest ? ev.target.closest("a[href^='#']") : null;
      if (a && a.getAttribute("href") === location.hash) {
        openFromHash();  /* the same hash again fires no hashchange */
      }
    });
    window.addEventListener("hashchange", openFromHash);
    openFromHash();
  }

  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", start);
  } else {
    start();
  }
})();
