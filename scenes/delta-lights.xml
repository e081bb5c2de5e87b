<!-- Delta lights beyond the point light: a directional light, two spot lights whose cutoff and beam edges fall on the floor, and a projector with a constant image. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="55"/>
        <transform name="to_world">
            <lookat origin="0, 4.5, 6.5" target="0, 0, -0.5" up="0, 1, 0"/>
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

    <!-- The floor, y = 0, normal +y. -->
    <shape type="rectangle" id="floor">
        <transform name="to_world"><matrix value="6 0 0 0   0 0 1 0   0 -6 0 0   0 0 0 1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="-1.6" y="0.7" z="0.2"/>
        <float name="radius" value="0.7"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.4, 0.3"/></bsdf>
    </shape>
    <shape type="sphere" id="mirror">
        <point name="center" x="1.7" y="0.6" z="1.2"/>
        <float name="radius" value="0.6"/>
        <bsdf type="conductor"/>
    </shape>

    <!-- Light travels along (0.3, -1, -0.4): shadows fall towards -z. -->
    <emitter type="directional">
        <vector name="direction" x="0.3" y="-1" z="-0.4"/>
        <rgb name="irradiance" value="0.35, 0.35, 0.45"/>
    </emitter>
    <!-- A warm spot straight down onto the ball's left side: cutoff 25 deg, beam 15 deg. -->
    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="-2.2, 4, 0.5" target="-2.2, 0, 0.5" up="0, 0, -1"/>
        </transform>
        <float name="cutoff_angle" value="25"/>
        <float name="beam_width" value="15"/>
        <rgb name="intensity" value="40, 30, 15"/>
    </emitter>
    <!-- A slanted blue spot with the default beam (3/4 of the cutoff). -->
    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="2.5, 3, -1.5" target="1, 0, -1" up="0, 1, 0"/>
        </transform>
        <float name="cutoff_angle" value="30"/>
        <rgb name="intensity" value="8, 16, 40"/>
    </emitter>
    <!-- A projector facing down: a square of green light on the floor behind the ball. -->
    <emitter type="projector">
        <transform name="to_world">
            <lookat origin="0.2, 4, -2.2" target="0.2, 0, -2.2" up="0, 0, -1"/>
        </transform>
        <float name="fov" value="30"/>
        <rgb name="irradiance" value="0.3, 1.0, 0.4"/>
        <float name="scale" value="2"/>
    </emitter>
</scene>
