<!-- An envmap background (a lat-long EXR) reflected in gold and copper (Mitsuba's named conductor materials) and seen through glass; spectral reflectances and spectral light emission. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1.6, 5.5" target="0, 0.7, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
            <string name="component_format" value="float32"/>
        </film>
    </sensor>

    <!-- A floor disk of 3 units, y = 0, with a uniform spectral reflectance. -->
    <shape type="rectangle" id="floor">
        <transform name="to_world"><matrix value="3 0 0 0   0 0 1 0   0 -3 0 0   0 0 0 1"/></transform>
        <bsdf type="diffuse"><spectrum name="reflectance" value="0.6"/></bsdf>
    </shape>
    <shape type="sphere" id="material-Au">
        <point name="center" x="-1.3" y="0.8" z="0"/>
        <float name="radius" value="0.8"/>
        <bsdf type="conductor"><string name="material" value="Au"/></bsdf>
    </shape>
    <shape type="sphere" id="material-Cu">
        <point name="center" x="1.3" y="0.8" z="0"/>
        <float name="radius" value="0.8"/>
        <bsdf type="conductor"><string name="material" value="Cu"/></bsdf>
    </shape>
    <shape type="sphere" id="glass">
        <point name="center" x="0" y="0.45" z="1.6"/>
        <float name="radius" value="0.45"/>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
    </shape>
    <!-- A diffuse ball with a spectral (wavelength list) reflectance: greenish. -->
    <shape type="sphere" id="ball">
        <point name="center" x="0" y="0.35" z="-1.2"/>
        <float name="radius" value="0.35"/>
        <bsdf type="diffuse"><spectrum name="reflectance" value="400:0.1, 500:0.5, 600:0.8"/></bsdf>
    </shape>

    <!-- Spectral emission: a bluish-white point light (wavelength list) and a uniform
         spectrum on a directional light, which Mitsuba's RGB variants make purple-ish. -->
    <emitter type="point">
        <point name="position" x="0.5" y="4" z="2.5"/>
        <spectrum name="intensity" value="400:30, 500:25, 600:20, 700:18"/>
    </emitter>
    <emitter type="directional">
        <vector name="direction" x="-0.5" y="-1" z="-0.3"/>
        <spectrum name="irradiance" value="0.3"/>
    </emitter>
    <emitter type="envmap">
        <string name="filename" value="textures/sky.exr"/>
        <float name="scale" value="1.5"/>
        <transform name="to_world"><rotate y="1" angle="40"/></transform>
    </emitter>
</scene>
