<!-- Thin dielectric panes in front of a checkerboard wall: light passes straight through with 1 - 2R/(1+R), reflects 2R/(1+R), and the panes still cast shadows. -->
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
            <lookat origin="0, 1.6, 4.5" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="point">
        <point name="position" x="1.5" y="3" z="2"/>
        <rgb name="intensity" value="14, 13, 12"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-2" y="2.5" z="0.5"/>
        <rgb name="intensity" value="5, 6, 8"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.15, 0.18, 0.22"/>
    </emitter>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    </shape>
    <shape type="rectangle" id="wall">
        <transform name="to_world"><scale x="3" y="2"/><translate y="1.2" z="-1.5"/></transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <transform name="to_uv"><scale x="6" y="4"/></transform>
                <rgb name="color0" value="0.85, 0.85, 0.8"/>
                <rgb name="color1" value="0.15, 0.2, 0.3"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="clear-pane">
        <transform name="to_world"><scale x="0.6" y="0.7"/><rotate y="1" angle="35"/><translate x="-0.6" y="0.75" z="0.6"/></transform>
        <bsdf type="thindielectric"/>
    </shape>
    <shape type="rectangle" id="tinted-pane">
        <transform name="to_world"><scale x="0.6" y="0.7"/><rotate y="1" angle="-60"/><translate x="0.8" y="0.75" z="0.3"/></transform>
        <bsdf type="thindielectric">
            <float name="int_ior" value="1.9"/>
            <rgb name="specular_transmittance" value="0.6, 0.9, 0.7"/>
            <texture type="checkerboard" name="specular_reflectance">
                <transform name="to_uv"><scale value="4"/></transform>
                <float name="color0" value="1"/>
                <float name="color1" value="0.3"/>
            </texture>
        </bsdf>
    </shape>
</scene>
