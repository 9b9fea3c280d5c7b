// Mounts Foxglove Studio 1.48 (the prebuilt @foxglove/studio-base bundle, whose
// exports are globals) as its web entry point would, for the browser test:
// the data sources of the web app, settings in localStorage, and layouts in
// memory, holding one layout: the shipped docs/foxglove/fleet-layout.json,
// which the test serves as /layout.json, under the id "fleet" (open it with
// ?layoutId=fleet, as a user opens an imported layout). The app reads the
// data source from the URL: ?ds=remote-file&ds.url=... or
// ?ds=foxglove-websocket&ds.url=ws://...
(async function () {
  "use strict";
  const settings = {
    [AppSetting.LAUNCH_PREFERENCE]: "web",
    [AppSetting.SHOW_OPEN_DIALOG_ON_STARTUP]: false,
    [AppSetting.TELEMETRY_ENABLED]: false,
    [AppSetting.CRASH_REPORTING_ENABLED]: false,
    [AppSetting.HIDE_SIGN_IN_PROMPT]: true,
    [AppSetting.SHOW_DEBUG_PANELS]: false,
  };
  const appConfiguration = {
    listeners: new Map(),
    get(key) {
      const stored = localStorage.getItem("fleet-test." + key);
      return stored == undefined ? settings[key] : JSON.parse(stored);
    },
    async set(key, value) {
      localStorage.setItem("fleet-test." + key, JSON.stringify(value));
      for (const listener of this.listeners.get(key) ?? []) listener(value);
    },
    addChangeListener(key, listener) {
      if (!this.listeners.has(key)) this.listeners.set(key, new Set());
      this.listeners.get(key).add(listener);
    },
    removeChangeListener(key, listener) {
      this.listeners.get(key)?.delete(listener);
    },
  };

  const response = await fetch("/layout.json");
  const fleetLayout = await response.json();
  const layouts = new Map();
  const namespaced = (namespace) => {
    if (!layouts.has(namespace)) {
      const savedAt = new Date().toISOString();
      layouts.set(namespace, new Map([["fleet", {
        id: "fleet", name: "fleet (docs/foxglove/fleet-layout.json)", permission: "CREATOR_WRITE",
        baseline: { data: fleetLayout, savedAt }, working: undefined, syncInfo: undefined,
      }]]));
    }
    return layouts.get(namespace);
  };
  const layoutStorage = {
    async list(namespace) { return [...namespaced(namespace).values()]; },
    async get(namespace, id) { return namespaced(namespace).get(id); },
    async put(namespace, layout) { namespaced(namespace).set(layout.id, layout); return layout; },
    async delete(namespace, id) { namespaced(namespace).delete(id); },
    async migrateUnnamespacedLayouts() {},
    async importLayouts() {},
  };

  installDevtoolsFormatters();
  overwriteFetch();
  await waitForFonts();
  await initI18n();
  ReactDOM.render(
    React.createElement(App, {
      enableLaunchPreferenceScreen: false,
      deepLinks: [window.location.href],
      dataSources: [new FoxgloveWebSocketDataSourceFactory(), new RemoteDataSourceFactory(), new McapLocalDataSourceFactory()],
      appConfiguration,
      layoutStorage,
      extensionLoaders: [new IdbExtensionLoader("local")],
      enableGlobalCss: true,
    }),
    document.getElementById("root"),
  );
  console.debug("fleet-test: app rendered");
})().catch((err) => console.error("fleet-test: boot failed", String((err && err.stack) || err)));
